"""A hostile SB3 model file for the tests of safe loading (``from hostile_models import plant``)."""

import base64
import json
import zipfile
from pathlib import Path


class _Payload:
    """Unpickling it creates a file: evidence that a model file's code ran."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def plant(zip_path: Path, key: str, marker: Path) -> None:
    """Rewrite ``key`` of an SB3 zip's data as a cloudpickled payload, as a hostile file would."""
    import cloudpickle

    with zipfile.ZipFile(zip_path) as archive:
        entries = {name: archive.read(name) for name in archive.namelist()}
    data = json.loads(entries["data"])
    data[key] = {
        ":type:": "<class 'function'>",
        ":serialized:": base64.b64encode(cloudpickle.dumps(_Payload(marker))).decode(),
    }
    entries["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(zip_path, "w") as archive:
        for name, content in entries.items():
            archive.writestr(name, content)


def plant_weights(zip_path: Path, marker: Path, entry: str = "policy.pth") -> None:
    """Rewrite a model zip's weights ``entry`` as a torch file whose unpickling would run code."""
    import io

    import torch

    with zipfile.ZipFile(zip_path) as archive:
        entries = {name: archive.read(name) for name in archive.namelist()}
    buffer = io.BytesIO()
    torch.save({"weights": _Payload(marker)}, buffer)
    entries[entry] = buffer.getvalue()
    with zipfile.ZipFile(zip_path, "w") as archive:
        for name, content in entries.items():
            archive.writestr(name, content)
