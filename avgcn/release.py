"""The Social-GAN ETH/UCY release: where it is published, fetching it, comparing a copy with it."""
from __future__ import annotations

import hashlib
import os
import re
import tempfile
import urllib.request
import zipfile
from collections.abc import Callable
from contextlib import AbstractContextManager, nullcontext
from pathlib import Path

from avgcn.checksums import RELEASE_SHA256
from avgcn.config import SCENES, SPLITS
from avgcn.data import DATA_ENV, DataError

# agrimgupta92/sgan scripts/download_data.sh fetches this archive with wget (there `?dl=0`);
# `?dl=1` asks Dropbox for the file itself rather than its preview page.
DATASETS_URL = "https://www.dropbox.com/s/8n02xqv3l9q18r1/datasets.zip?dl=1"
TIMEOUT_S = 30
CHUNK = 1 << 16

IDENTICAL = "identical to the Social-GAN release"
DIFFERENT = "DIFFERS from the Social-GAN release"
UNKNOWN = "not in release"
MISSING = "missing (in the release, not in this folder)"

# scene/split/name.txt anywhere in an archive (the release nests it under datasets/); names
# starting with "." (macOS ._ resource files) are not data
_MEMBER = re.compile(rf"(?:^|/)((?:{'|'.join(SCENES)})/(?:{'|'.join(SPLITS)})/[^/.][^/]*\.txt)$")

# progress(total_bytes) -> a context manager with update(n_bytes), e.g. typer.progressbar
ProgressFactory = Callable[[int], AbstractContextManager]


def file_sha256(path: Path) -> str:
    """Hex sha256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def data_files(data_dir: str | Path) -> list[str]:
    """Keys ``scene/split/name.txt`` of the trajectory files under ``data_dir``, sorted."""
    root = Path(data_dir)
    return sorted(f"{s}/{sp}/{p.name}" for s in SCENES for sp in SPLITS
                  for p in (root / s / sp).glob("*.txt"))


def compare_with_release(data_dir: str | Path) -> dict[str, str]:
    """Status of every file here and in the release: IDENTICAL, DIFFERENT, UNKNOWN or MISSING."""
    root = Path(data_dir)
    status = {}
    for key in data_files(root):
        expected = RELEASE_SHA256.get(key)
        if expected is None:
            status[key] = UNKNOWN
        else:
            status[key] = IDENTICAL if file_sha256(root / key) == expected else DIFFERENT
    for key in RELEASE_SHA256:
        status.setdefault(key, MISSING)
    return dict(sorted(status.items()))


def _offline_error(url: str, reason: object) -> DataError:
    return DataError(
        f"cannot download {url} ({reason}); without network, point --data or ${DATA_ENV} at a "
        "local copy of ETH/UCY in the Social-GAN layout (scene/split/*.txt), "
        "e.g. --data ../shared/datasets/eth_ucy"
    )


def fetch(url: str, dest: Path, progress: ProgressFactory | None = None) -> Path:
    """Download ``url`` to ``dest`` through a temporary file in the same folder, then rename."""
    dest.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".part", dir=dest.parent)
    tmp = Path(tmp_name)
    try:
        with os.fdopen(fd, "wb") as out, urllib.request.urlopen(url, timeout=TIMEOUT_S) as resp:
            total = int(resp.headers.get("Content-Length") or 0)
            with (progress(total) if progress and total else nullcontext()) as bar:
                while chunk := resp.read(CHUNK):
                    out.write(chunk)
                    if bar is not None:
                        bar.update(len(chunk))
        os.replace(tmp, dest)
    except (OSError, ValueError) as e:  # URLError and HTTPError are OSErrors; ValueError: bad URL
        raise _offline_error(url, getattr(e, "reason", None) or e) from None
    finally:
        tmp.unlink(missing_ok=True)
    return dest


def extract(archive: Path, data_dir: Path) -> list[str]:
    """Write the archive's ``scene/split/*.txt`` members to ``data_dir/scene/split/``."""
    if not zipfile.is_zipfile(archive):
        raise DataError(f"{archive}: the download is not a zip archive (did the release move?)")
    written = []
    with zipfile.ZipFile(archive) as z:
        for info in z.infolist():
            m = _MEMBER.search(info.filename)
            if info.is_dir() or not m or "__MACOSX" in info.filename:
                continue
            target = data_dir / m.group(1)  # the regex admits no '..' or absolute parts
            target.parent.mkdir(parents=True, exist_ok=True)
            tmp = target.with_suffix(".part")
            tmp.write_bytes(z.read(info))
            os.replace(tmp, target)
            written.append(m.group(1))
    if not written:
        raise DataError(f"{archive}: no scene/split/*.txt files in the archive")
    return written


def download(data_dir: str | Path, url: str | None = None,
             progress: ProgressFactory | None = None) -> dict[str, str]:
    """Fetch the release into ``data_dir``, extract it and check every file's sha256.

    Returns :func:`compare_with_release` of the result; raises DataError when a release file is
    missing or differs after extraction.
    """
    data_dir = Path(data_dir)
    archive = fetch(url or DATASETS_URL, data_dir / "datasets.zip", progress)
    try:
        extract(archive, data_dir)
    finally:
        archive.unlink(missing_ok=True)
    status = compare_with_release(data_dir)
    bad = [k for k, v in status.items() if v in (DIFFERENT, MISSING)]
    if bad:
        raise DataError(f"{len(bad)} file(s) do not match the release after download, "
                        f"e.g. {bad[0]}: {status[bad[0]]}")
    return status
