"""Terminal rendering of a commissioning: each commission.json key, its value and what it means for `suture run`."""

from __future__ import annotations

from typing import Any


def print_commission(result: Any, title: str) -> None:
    """A rich table on stdout: key, measured value, meaning; `ok` last, green or red."""
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    from ..commissioning.result import meanings

    table = Table(title=title, show_header=True, header_style="bold")
    table.add_column("key")
    table.add_column("value", justify="right")
    table.add_column("what it means for `suture run`")
    for key, value, meaning in meanings(result):
        if key == "ok":
            value = f"[green]{value}[/green]" if result.ok else f"[red]{value}[/red]"
        table.add_row(key, value, escape(meaning))
    Console().print(table)
