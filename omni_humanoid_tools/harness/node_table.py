"""README.md's node table, written from the node registry (``omni-humanoid params``).

One row per node of :data:`~omni_humanoid_tools.node_registry.NODES` (executable, topics
subscribed and published, rate, role; rates and roles filled in with the configs'
defaults), then the harness's own row. It lives between :data:`START` and :data:`END` in
README.md; ``omni-humanoid params`` rewrites that block, and ``params --check`` (and
test_config_files.py) fails while it is stale.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from omni_humanoid_ros.topics import ALL_TOPICS, Topic
from omni_humanoid_tools.node_registry import CLI_EXECUTABLE, NODES

START = "<!-- node-table:start -->"
END = "<!-- node-table:end -->"


def _topics(topics: Sequence[Topic], configurable: bool = False) -> str:
    if tuple(topics) == ALL_TOPICS:
        every = f"all {len(ALL_TOPICS)} of `omni_humanoid_ros/topics.py`"
        return f"its `topics` (default: {every})" if configurable else every
    return ", ".join(f"`{topic.name}`" for topic in topics)


def render_node_table(commands: Sequence[str]) -> str:
    """The Markdown table; ``commands`` are the harness's subcommands, for its row."""
    rows = ["| executable | subscribes | publishes | rate (sim time) | role |",
            "| --- | --- | --- | --- | --- |"]
    for name, info in NODES.items():
        defaults = info.defaults()
        subscribes = _topics(info.subscribes, "topics" in defaults)
        rows.append(f"| `{name}` | {subscribes} | {_topics(info.publishes)} | "
                    f"{info.rate.format(**defaults)} | {info.role.format(**defaults)} |")
    rows.append(f"| `{CLI_EXECUTABLE}` | | | | the harness: "
                f"{', '.join(f'`{c}`' for c in commands)} |")
    return "\n".join(rows) + "\n"


def with_node_table(text: str, table: str) -> str:
    """``text`` (README.md) with ``table`` between its markers.

    Raises:
        ValueError: the markers are missing or out of order.
    """
    start, end = text.find(START), text.find(END)
    if start < 0 or end < start:
        raise ValueError(f"no {START} ... {END} block")
    return f"{text[:start]}{START}\n\n{table}\n{text[end:]}"


def readme_for(out: Path, readme: Path | None) -> Path | None:
    """The README whose block ``omni-humanoid params --out out`` writes or checks: ``readme``
    if given, else the README.md beside ``out`` if it has a block (else none).

    Raises:
        ValueError: ``readme`` was given and has no block, or is not a file.
    """
    path = readme if readme is not None else out.resolve().parent / "README.md"
    has_block = path.is_file() and START in path.read_text(encoding="utf-8")
    if readme is not None and not has_block:
        raise ValueError(f"{readme}: no file with a {START} ... {END} block")
    return path if has_block else None


def readme_is_current(path: Path, table: str) -> bool:
    """Whether the README at ``path`` holds ``table`` in its block (false without one)."""
    text = path.read_text(encoding="utf-8")
    try:
        return with_node_table(text, table) == text
    except ValueError:
        return False


def write_node_table(path: Path, table: str) -> None:
    """Rewrite the block of the README at ``path``.

    Raises:
        ValueError: the README has no block.
    """
    text = path.read_text(encoding="utf-8")
    new = with_node_table(text, table)
    if new != text:
        path.write_text(new, encoding="utf-8")
