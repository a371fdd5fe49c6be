"""Report sections rendered from results files, so that the numbers in a report are those of the JSON."""

from __future__ import annotations

import re
from pathlib import Path


def replace_block(report: str | Path, name: str, markdown: str) -> None:
    """Replace the block ``<!-- begin NAME -->`` ... ``<!-- end NAME -->`` of a Markdown report.

    Parameters
    ----------
    report
        The Markdown file; it must already hold both markers (a report says where its generated
        parts go).
    name
        Block name, e.g. ``coupled-speed``.
    markdown
        The new content between the markers.
    """
    path = Path(report)
    text = path.read_text()
    begin, end = f"<!-- begin {name} -->", f"<!-- end {name} -->"
    pattern = re.compile(re.escape(begin) + r".*?" + re.escape(end), re.S)
    if len(pattern.findall(text)) != 1:
        raise ValueError(f"{path}: expected one block '{begin}' ... '{end}', found {len(pattern.findall(text))}")
    body = markdown.strip("\n")
    path.write_text(pattern.sub(lambda _: f"{begin}\n{body}\n{end}", text))
