"""A GLB file's bytes from its glTF JSON and its binary buffer, laid out as glTF 2.0 says (written here, for tests)."""

import json
import struct


def glb_bytes(gltf: dict, binary: bytes) -> bytes:
    """The 12-byte header, the JSON chunk (padded with spaces) and the BIN chunk (padded with zeros) to 4 bytes."""
    binary = bytes(binary) + b"\0" * (-len(binary) % 4)
    text = json.dumps(gltf).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<I4s", len(text), b"JSON") + text + struct.pack("<I4s", len(binary), b"BIN\0") + binary
    return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body
