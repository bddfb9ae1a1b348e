"""The audit's text, rendered as markdown: the prompt panel and the conversation panels.

Kept apart from the Rerun logging (`recording`) because it is plain string work with its
own rules: training text is shown verbatim, so every character CommonMark would read as
markup is escaped, and line breaks and leading spaces survive. Nothing here imports Rerun.
"""

from __future__ import annotations

import posixpath
import re
from collections.abc import Mapping, Sequence
from typing import Any

from llara_data.episode import Episode

Row = Mapping[str, Any]


def object_name(episode: Episode, object_id: int) -> str:
    """The object's name, or its bare id where the episode does not list it."""
    try:
        return episode.object(object_id).name
    except KeyError:
        return f"object {object_id}"


def prompt_markdown(episode: Episode) -> str:
    """The prompt, what each placeholder shows, the episode's facts and its objects."""
    lines = [
        f"### {escape_markdown(episode.prompt)}",
        "",
    ]
    for name in sorted(episode.prompt_assets):
        asset = episode.prompt_assets[name]
        shown = ", ".join(object_name(episode, object_id) for object_id in asset.object_ids)
        lines.append(f"- `{{{name}}}` is **{escape_markdown(shown)}** ({asset.kind})")
    lines += [
        "",
        f"`{episode.task}` · partition {episode.partition} · seed {episode.seed} · {episode.source}"
        f" · {len(episode.actions)} action(s) · success **{episode.success}** · {episode.end_effector}",
        "",
        "**Objects** (segmentation id: name, role)",
        "",
    ]
    lines += [
        f"- {obj.object_id}: {escape_markdown(obj.name)} ({obj.role})"
        for obj in sorted(episode.objects, key=lambda obj: obj.object_id)
    ]
    return "\n".join(lines)


# Every ASCII punctuation character CommonMark gives a meaning to (a backslash before any
# ASCII punctuation is a valid escape, so escaping one too many is harmless).
_MARKDOWN_SPECIAL = set("\\`*_[]<>#|~&!")


def escape_markdown(text: str) -> str:
    """Show training text verbatim: its `<p>`/`<b>` tags must not be read as HTML or markup."""
    return "".join(f"\\{ch}" if ch in _MARKDOWN_SPECIAL else ch for ch in text)


# A line starting like a list item, heading underline or rule would be read as one.
_LINE_START_MARKUP = re.compile(r"^(\s*)(\d*)([-+=.)])")


def verbatim(text: str) -> str:
    """Escaped text whose line breaks stay line breaks (multi-step answers are one per line)
    and whose leading spaces are kept (four would otherwise start a code block)."""
    lines = []
    for line in text.split("\n"):
        stripped = line.lstrip(" ")
        indent = "&nbsp;" * (len(line) - len(stripped))
        lines.append(indent + _LINE_START_MARKUP.sub(r"\1\2\\\3", escape_markdown(stripped)))
    return "  \n".join(lines)


def _image_names(row: Row) -> str:
    """The sample's images as `view/frame` (the `conversations.images` refs without the
    episode id and extension), e.g. `front/0`."""
    refs = row.get("images") or []
    names = []
    for ref in refs:
        parts = posixpath.splitext(str(ref))[0].split("/")
        names.append("/".join(parts[1:]) if len(parts) > 2 else "/".join(parts))
    return ", ".join(escape_markdown(name) for name in names) or "none"


def sample_markdown(row: Row) -> str:
    """One sample: a line of facts, then the query and the answer exactly as trained on.

    Small headings mark the two turns (the viewer's markdown has no visibly bold weight).
    """
    facts = [f"image {_image_names(row)}"]
    if row.get("variant"):
        facts.append(f"variant {escape_markdown(str(row['variant']))}")
    if row.get("template_id") is not None:
        facts.append(f"template {row['template_id']}")
    facts.append(f"sample {row['sample_id']}")
    return (
        f"*{' · '.join(facts)}*\n\n###### Human\n\n{verbatim(str(row['human']))}\n\n###### GPT\n\n{verbatim(str(row['gpt']))}\n"
    )


def conversation_markdown(dataset: str, step: int, n_steps: int, rows: Sequence[Row], on_prompt: Sequence[Row]) -> str:
    """All samples of one dataset at one step, each with its query and answer, then the
    dataset's samples on the prompt images (the same at every step). Steps are counted from
    1 here ("step 1 of 2"), as people count; the `step` timeline and column count from 0."""
    count = f"{len(rows)} sample{'s' if len(rows) != 1 else ''}" if rows else "no sample"
    name = escape_markdown(dataset)
    parts = [f"##### {name} · step {step + 1} of {n_steps} · {count}"]
    parts += [sample_markdown(row) for row in rows]
    if on_prompt:
        parts.append(f"##### {name} · on the prompt images · {len(on_prompt)}")
        parts += [sample_markdown(row) for row in on_prompt]
    return "\n\n---\n\n".join(parts)
