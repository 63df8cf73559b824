"""The image files a preview writes: their formats, and a render that replaces an old picture whole."""

from __future__ import annotations

import os
import secrets

from .file_targets import replaced_file

# What pyvista (VTK) writes by the extension, which it knows in lower case only.
IMAGE_EXTENSIONS = {"png": ".png", "jpg": ".jpg", "jpeg": ".jpg"}


def image_extension(path) -> str | None:
    """``.png`` / ``.jpg`` (for ``.jpeg`` too, any case) for an image path pyvista can write, else None."""
    name = os.fspath(path)
    ext = name.lower().rsplit(".", 1)[-1] if "." in os.path.basename(name) else ""
    return IMAGE_EXTENSIONS.get(ext)


def temporary_beside(path) -> str:
    """A new temporary name in the folder of the image ``path``, ending in its format's lower-case extension.

    What a picture is rendered to before it is moved into place (so a failed
    render never replaces an existing picture with part of one). Of fixed
    length: a valid target name of any length has a valid temporary one.
    Beside the file a symbolic link ``path`` names, which the picture then
    replaces (:func:`perlin_warp.file_targets.replaced_file`).
    """
    folder = os.path.dirname(os.path.abspath(replaced_file(path)))
    return os.path.join(folder, f".perlin-warp-{secrets.token_hex(6)}.tmp{image_extension(path)}")
