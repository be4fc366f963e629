"""A lab archive converted on a Dask distributed cluster: one task per recording, the
summaries gathered, a failing file reported without stopping the others.

    from dask.distributed import Client
    from armcomfort.distributed import convert_archive

    client = Client("tcp://scheduler.lab:8786")    # or Client(LocalCluster(n_workers=2))
    outcomes = convert_archive(client, sorted(Path("archive").glob("*.mcap")), "converted/")
    failed = [o for o in outcomes if not o["ok"]]

Every worker needs the armcomfort package installed, and the inputs and the output
directory on a file system they all see.
"""

from __future__ import annotations

import os
from typing import Any, Dict, Iterable, List, Union

from ._core import PathLike, convert
from ._errors import Error


def convert_one(input: str, output: str, options: Dict[str, Any]) -> Dict[str, Any]:
    """One task: converts ``input`` to ``output``; the outcome as a plain dict (``ok``,
    ``summary`` or the exception's ``error`` message and ``error_type``), never a raise, so
    one bad recording does not fail the gather."""
    try:
        summary = convert(input, output, **options)
        return {"input": input, "output": output, "ok": True, "summary": summary,
                "error": None, "error_type": None}
    except Error as e:
        return {"input": input, "output": output, "ok": False, "summary": None,
                "error": str(e), "error_type": type(e).__name__}


def convert_archive(
    client: Any,
    inputs: Iterable[PathLike],
    output_dir: PathLike,
    **options: Any,
) -> List[Dict[str, Any]]:
    """Converts every recording of ``inputs`` into ``output_dir`` (the output takes the
    input's file name) on the Dask ``client``'s cluster, one task per recording, with
    :func:`armcomfort.convert`'s options. Returns one outcome dict per input, in input order
    (see :func:`convert_one`)."""
    out = os.fspath(output_dir)
    if not os.path.isdir(out):
        os.makedirs(out, exist_ok=True)
    futures = []
    for i in inputs:
        src = os.fspath(i)
        dst = os.path.join(out, os.path.basename(src))
        futures.append(client.submit(convert_one, src, dst, dict(options), pure=False))
    return list(client.gather(futures))


PathOrPaths = Union[PathLike, Iterable[PathLike]]
