"""Runs PyKrige 1.7.3's own 2-D Ordinary and Universal Kriging tests
(tests/test_core.py of its source distribution) against ipp.kriging.

The sdist is downloaded at run time from the package index (PyPI's simple
API, or $PIP_INDEX_URL's), checked against its SHA-256 and never copied
into the tree. The shim changes only the two imports
(``from pykrige.ok import OrdinaryKriging`` and ``from pykrige.uk import
UniversalKriging`` become ipp.kriging's); everything else in the file
(kriging_tools, variogram_models, core, the 3-D classes) stays PyKrige's.
Then pytest runs the 2-D OK and UK tests listed below and the counts are
printed. Exit status: pytest's.

Usage: python scripts/pykrige_suite.py [--keep DIR] [pytest args...]
"""

import hashlib
import html.parser
import os
import re
import subprocess
import sys
import tarfile
import tempfile
import urllib.parse
import urllib.request

VERSION = "1.7.3"
SHA256 = "4f06623f9a2c5c5f637d802432ea7843af1b8b5aed33628466224691c52f177c"
SDIST = f"pykrige-{VERSION}.tar.gz"

# The 2-D tests of the two classes (the others test PyKrige's internals,
# its 3-D classes, or run against PyKrige itself).
TESTS = [
    # Ordinary Kriging
    "test_non_exact", "test_ok", "test_ok_update_variogram_model", "test_ok_get_variogram_points",
    "test_ok_execute", "test_cython_ok", "test_ok_backends_produce_same_result", "test_kriging_tools",
    "test_ok_geographic", "test_ok_geographic_vs_euclid", "test_ok_geometric_closest_points",
    # Universal Kriging
    "test_uk", "test_uk_update_variogram_model", "test_uk_get_variogram_points",
    "test_uk_calculate_data_point_zscalars", "test_uk_execute_single_point", "test_uk_execute",
    "test_uk_backends_produce_same_result", "test_uk_three_primary_drifts", "test_uk_specified_drift",
    "test_uk_functional_drift", "test_uk_with_external_drift",
    # Both
    "test_ok_uk_produce_same_result", "test_force_exact", "test_custom_variogram", "test_gstools_variogram",
    "test_pseudo_2d",
]


class _Links(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.links = []

    def handle_starttag(self, tag, attrs):
        if tag == "a":
            self.links += [v for k, v in attrs if k == "href"]


def download(dest):
    """The sdist from the index's simple page, its hash checked."""
    index = os.environ.get("PIP_INDEX_URL", "https://pypi.org/simple").rstrip("/")
    page_url = f"{index}/pykrige/"
    with urllib.request.urlopen(page_url, timeout=120) as r:
        parser = _Links()
        parser.feed(r.read().decode("utf-8", "replace"))
    hits = [h for h in parser.links if urllib.parse.urlparse(h).path.endswith("/" + SDIST)]
    if not hits:
        sys.exit(f"{page_url}: no {SDIST} listed")
    url = urllib.parse.urljoin(page_url, hits[0].split("#")[0])
    path = os.path.join(dest, SDIST)
    with urllib.request.urlopen(url, timeout=300) as r, open(path, "wb") as f:
        f.write(r.read())
    with open(path, "rb") as f:
        got = hashlib.sha256(f.read()).hexdigest()
    if got != SHA256:
        sys.exit(f"{url}: SHA-256 {got}, expected {SHA256}")
    return path


def shim(src):
    """test_core.py with only the two imports swapped."""
    swaps = {
        "from pykrige.ok import OrdinaryKriging\n": "from ipp.kriging import OrdinaryKriging\n",
        "from pykrige.uk import UniversalKriging\n": "from ipp.kriging import UniversalKriging\n",
    }
    for old, new in swaps.items():
        if src.count(old) != 1:
            sys.exit(f"test_core.py: expected one line {old.strip()!r}")
        src = src.replace(old, new)
    return src


def main(argv):
    keep = None
    if argv[:1] == ["--keep"]:
        keep, argv = argv[1], argv[2:]
    work = keep or tempfile.mkdtemp(prefix="pykrige-suite-")
    os.makedirs(work, exist_ok=True)
    with tarfile.open(download(work)) as tar:
        members = [m for m in tar.getmembers()
                   if re.fullmatch(rf"pykrige-{VERSION}/tests/(test_core\.py|test_data/[^/]+)", m.name)]
        tar.extractall(work, members)
    tests = os.path.join(work, f"pykrige-{VERSION}", "tests")
    path = os.path.join(tests, "test_core.py")
    with open(path) as f:
        src = f.read()
    with open(path, "w") as f:
        f.write(shim(src))
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-rfEs",
           *(f"test_core.py::{t}" for t in TESTS), *argv]
    r = subprocess.run(cmd, cwd=tests, capture_output=True, text=True)
    sys.stdout.write(r.stdout)
    sys.stderr.write(r.stderr)
    counts = re.findall(r"(\d+) (passed|failed|error|errors|skipped|deselected)", r.stdout)
    print("PyKrige 1.7.3 test_core.py, 2-D OK and UK against ipp.kriging:",
          ", ".join(f"{n} {k}" for n, k in counts) or "no result")
    return r.returncode


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
