"""Built-in scenario files (``<name>.toml`` next to this module), named by their stems: every command that
takes a scenario takes a file or a built-in name, which ``resolve`` turns into a path.
"""

from __future__ import annotations

from pathlib import Path

from protocol.errors import ScenarioError

_DIRECTORY = Path(__file__).parent


def builtin_names() -> list[str]:
    """Names of the built-in scenarios (the file stems), sorted."""
    return sorted(path.stem for path in _DIRECTORY.glob("*.toml"))


def builtin_path(name: str) -> Path:
    """Path of the built-in scenario ``name``; ScenarioError listing the valid names if there is none."""
    names = builtin_names()
    if name not in names:
        raise ScenarioError("scenario", f"unknown built-in scenario {name!r} (valid: {', '.join(names)})")
    return _DIRECTORY / f"{name}.toml"


def resolve(path_or_name: str | Path) -> Path:
    """A Path, or a string with a suffix or a directory part, is a file; any other string a built-in name."""
    if isinstance(path_or_name, Path):
        return path_or_name
    candidate = Path(path_or_name)
    if candidate.suffix or len(candidate.parts) > 1:
        return candidate
    return builtin_path(path_or_name)


def builtin_description(name: str) -> str:
    """The first sentence of the comment that opens the built-in scenario ``name``'s file."""
    comment = []
    for line in builtin_path(name).read_text().splitlines():
        if not line.startswith("#"):
            break
        comment.append(line.lstrip("#").strip())
    text = " ".join(part for part in comment if part)
    end = text.find(". ")
    return text if end < 0 else text[: end + 1]
