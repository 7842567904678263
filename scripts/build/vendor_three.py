"""Vendor three.js for the report's offline 3D viewer (``eri3d/app/web/vendor/``).

Fetches the pinned npm package with ``npm pack three@0.170.0`` (the npm registry), copies
the four files the viewer embeds and the LICENSE, and checks them against
``SHA256SUMS`` (so re-running it proves the committed files are the package's own).
Nothing is fetched when the report is viewed.
"""

from __future__ import annotations

import hashlib
import subprocess
import tarfile
import tempfile
from pathlib import Path

VERSION = "0.170.0"
DEST = Path(__file__).resolve().parents[2] / "eri3d" / "app" / "web" / "vendor" / f"three-{VERSION}"
FILES = {
    "build/three.module.min.js": "three.module.min.js",
    "examples/jsm/loaders/GLTFLoader.js": "GLTFLoader.js",
    "examples/jsm/controls/OrbitControls.js": "OrbitControls.js",
    "examples/jsm/utils/BufferGeometryUtils.js": "BufferGeometryUtils.js",
    "LICENSE": "LICENSE",
}


def main() -> None:
    expected = dict(line.split()[::-1] for line in (DEST / "SHA256SUMS").read_text().splitlines())
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run(["npm", "pack", f"three@{VERSION}", "--silent"], cwd=tmp, check=True, capture_output=True)
        with tarfile.open(Path(tmp) / f"three-{VERSION}.tgz") as tar:
            for src, name in FILES.items():
                data = tar.extractfile(f"package/{src}").read()
                digest = hashlib.sha256(data).hexdigest()
                if digest != expected[name]:
                    raise SystemExit(f"{name}: sha256 {digest} differs from SHA256SUMS {expected[name]}")
                (DEST / name).write_bytes(data)
    print(f"three.js {VERSION}: {len(FILES)} files verified and written to {DEST}")


if __name__ == "__main__":
    main()
