"""A minimal HTML table reader for the report tests (standard library only)."""
from __future__ import annotations

from html.parser import HTMLParser


class _Tables(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.tables: list[list[list[str]]] = []
        self.images: list[dict[str, str]] = []
        self.ids: list[str] = []
        self._depth = 0
        self._cell: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if "id" in a:
            self.ids.append(a["id"])
        if tag == "table":
            self.tables.append([])
        elif tag == "tr" and self.tables:
            self.tables[-1].append([])
        elif tag in ("td", "th"):
            self._cell = []
        elif tag == "img":
            self.images.append(a)

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None and self.tables and self.tables[-1]:
            self.tables[-1][-1].append("".join(self._cell).strip())
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def parse(html_text: str) -> _Tables:
    p = _Tables()
    p.feed(html_text)
    return p


def table_with(parsed: _Tables, *headers: str) -> list[list[str]]:
    """The first table whose header row starts with ``headers`` (rows including the header)."""
    for t in parsed.tables:
        if t and tuple(t[0][: len(headers)]) == headers:
            return t
    raise AssertionError(f"no table with headers {headers}; tables start with {[t[0][:2] for t in parsed.tables if t]}")
