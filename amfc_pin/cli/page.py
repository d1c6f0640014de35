"""``amfc-pin report``: one static HTML page of the tables, figures, designs and commands in a folder."""

from __future__ import annotations

import argparse

from ..errors import AmfcPinError, ExitCode
from ..outputs import prepare_outputs
from ..report.page import collect, files_read, write_page


def command(args: argparse.Namespace) -> int:
    """Write the page of what ``DIR`` holds; the exit code."""
    if not args.folder:  # pathlib would read it as the current folder, unasked
        raise AmfcPinError("DIR is empty; give the folder that reproduce, evaluate, tune or sweep wrote (. for the"
                           " current folder)")  # fmt: skip
    folders = collect(args.folder)  # a missing folder, or one with nothing to report, is refused before any file
    prepare_outputs([("--out", args.out)], [("DIR's", path) for path in files_read(args.folder, folders)])
    print(f"wrote {write_page(args.folder, args.out, folders)}")
    return ExitCode.OK
