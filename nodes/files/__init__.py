"""Generic file artefact nodes: arrange the files that other nodes produce in the output folder.

Nodes: ``files.under`` (place files below a folder), ``files.merge`` (one set of files from several).
"""

from hairgraph import Files, NodeError, node

__all__ = ["under", "merge"]


@node("files.under", version=1)
def under(files: Files, *, folder: str) -> Files:
    """The same files, named below ``folder`` in the output folder.

    Parameters
    ----------
    files : Files
        Files from any node (renders, a report, USD layers).
    folder : str
        A relative folder (POSIX separators; no absolute path, no ``..``).

    Returns
    -------
    Files
        ``folder/<name>`` for every file.

    Notes
    -----
    Lets one graph output the files of several nodes that name theirs alike
    (``index.html``, ``renders/front.png``) without collisions.

    Examples
    --------
    >>> under(Files.from_mapping({"index.html": b"<html/>"}), folder="report").names
    ('report/index.html',)
    """
    try:
        return files.under(folder)
    except Exception as exc:  # HairgraphError from the path check
        raise NodeError(str(exc), input="folder") from None


@node("files.merge", version=1)
def merge(first: Files, second: Files | None = None, third: Files | None = None, fourth: Files | None = None) -> Files:
    """Several sets of files as one (a later set wins where names repeat).

    Parameters
    ----------
    first, second, third, fourth : Files
        Sets of files; all but the first are optional.

    Returns
    -------
    Files
        Every file, sorted by name.

    Examples
    --------
    >>> merge(Files.from_mapping({"a": b"1"}), Files.from_mapping({"b": b"2"})).names
    ('a', 'b')
    """
    return first.merged([f for f in (second, third, fourth) if f is not None])
