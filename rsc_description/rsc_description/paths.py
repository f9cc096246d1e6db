"""Find a file a package ships: its installed share folder first, else the source tree.

ROS-free: the ament index is used when it is importable (installed workspace, or a full
ROS install), so cores and their tests also work from a bare source checkout.
"""

from __future__ import annotations

from pathlib import Path


def shipped_path(package: str, relative: str, source_root: Path) -> Path:
    """``share/<package>/<relative>`` if it exists, else ``source_root / relative``.

    Parameters
    ----------
    package : str
        ROS package name, e.g. ``"rsc_bringup"``.
    relative : str
        Path inside the share folder, e.g. ``"graphs"`` or ``"models/slip_gru.pt"``.
    source_root : Path
        The package's folder in the source tree (where ``relative`` lives there).

    Returns
    -------
    Path
        The first that exists; the source-tree path otherwise (the caller reports it).
    """
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError:
        get_package_share_directory = None
    if get_package_share_directory is not None:
        try:
            p = Path(get_package_share_directory(package)) / relative
            if p.exists():
                return p
        except PackageNotFoundError:
            pass
    return Path(source_root) / relative
