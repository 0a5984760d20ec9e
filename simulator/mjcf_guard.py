"""A spawn request's MJCF is untrusted: checked before MuJoCo sees it, so it cannot read files or allocate
without bound.

MuJoCo's parser opens whatever an MJCF names: ``<include file>``, mesh, texture, height-field and skin files,
``<model file>``, relative to ``compiler``'s ``meshdir``/``texturedir``/``assetdir``. Giving it an empty asset
dictionary does not stop it: it falls back to the file system. Elements such as ``size memory``, textures,
height fields, composites and ``replicate`` make it allocate in proportion to numbers in the text, not to the
text's size. So the check is an allowlist: a robot is bodies, joints, geoms (primitives), sites, inertials,
materials, contacts and actuators; any other element, any attribute that names a file or a directory, and
any DTD (entities) are refused with the reason.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

from protocol.errors import FieldError

ALLOWED_ELEMENTS = frozenset(
    {
        "mujoco", "compiler", "default", "worldbody", "body", "frame", "joint", "freejoint", "geom", "site",
        "inertial", "camera", "asset", "material", "contact", "pair", "exclude", "actuator", "general",
        "motor", "position", "velocity",
    }
)  # fmt: skip
"""elements a robot's description may use; none of them reads a file or allocates per a number it holds"""

_FILE_ATTRIBUTE = re.compile(r"file.*|.*dir")
_DTD = re.compile(r"<!\s*(DOCTYPE|ENTITY)", re.IGNORECASE)


class MjcfRefused(FieldError):
    """An MJCF was refused before compiling; ``field`` names the element or attribute."""


def check_untrusted_mjcf(mjcf: str, field: str = "spawn_request.mjcf") -> None:
    """Refuse ``mjcf`` unless it only uses ``ALLOWED_ELEMENTS`` and names no file; raise MjcfRefused."""
    if _DTD.search(mjcf):
        raise MjcfRefused(field, "a DTD (<!DOCTYPE> or <!ENTITY>) is not allowed in a robot's MJCF")
    try:
        root = ET.fromstring(mjcf)
    except ET.ParseError as exc:
        raise MjcfRefused(field, f"not a valid MJCF: not well-formed XML ({exc})") from None
    for element in root.iter():
        if not isinstance(element.tag, str):  # comments and processing instructions carry no model
            continue
        if element.tag not in ALLOWED_ELEMENTS:
            what = "reads files" if element.tag == "include" else "is not allowed in a robot's description"
            raise MjcfRefused(
                f"{field}.<{element.tag}>", f"<{element.tag}> {what} (allowed: primitives only)"
            )
        for name, value in element.attrib.items():
            if _FILE_ATTRIBUTE.fullmatch(name):
                raise MjcfRefused(
                    f"{field}.<{element.tag}>.{name}",
                    f"names a file or directory ({value!r}); the simulator reads no file for a spawn request",
                )
