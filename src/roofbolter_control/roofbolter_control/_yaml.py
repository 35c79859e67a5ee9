"""The one place the control core reads a YAML file (through the project's YAML 1.2 loader).

The loader is :mod:`roofbolter_ros.yamlio` (pure Python, no rclpy): the only module of
another package the control core imports; it also finds a file another package ships.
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
    from roofbolter_ros.yamlio import load_yaml as _load

    return _load(path, error_class)


def package_file(package: str, *parts: str) -> str:
    """
    Return the path of a file ``package`` ships (``roofbolter_ros.yamlio.package_path``).

    Parameters
    ----------
    package : str
        The package, e.g. 'roofbolter_plant'.
    *parts : str
        Path components below its directory, e.g. 'config', 'hydraulics.yaml'.

    Returns
    -------
    str
        The source-tree path if it exists, else the installed one if it exists, else the
        source-tree path.
    """
    from roofbolter_ros.yamlio import package_path

    return package_path(*parts, package=package)
