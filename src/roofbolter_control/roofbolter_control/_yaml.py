"""The one place the control core reads a YAML file (through the project's YAML 1.2 loader).

At the merge of issue 11 the loader moves to ``roofbolter_ros.yamlio`` (the only package the
core may import); until then it is ``roofbolter_plant._yamlio`` (pure Python, no plant model).
"""

from typing import Any, Type


def load_yaml(path: str, error_class: Type[Exception]) -> Any:
    """
    Read one YAML 1.2 document from ``path``.

    Parameters
    ----------
    path : str
        The file.
    error_class : type
        The exception raised (naming the file) if it cannot be read or parsed.

    Returns
    -------
    object
        The document (mappings are dicts).
    """
    from roofbolter_plant._yamlio import load_yaml as _load    # -> roofbolter_ros.yamlio

    return _load(path, error_class)
