"""The rendered book works without a network: MathJax comes from the build itself, and no page loads a script
from elsewhere (the book's _config.yml, built on a one-page book)."""

import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_equations_render_from_the_book_itself(tmp_path):
    shutil.copy(ROOT / "_config.yml", tmp_path / "_config.yml")
    (tmp_path / "_toc.yml").write_text("format: jb-book\nroot: index\n")
    (tmp_path / "index.md").write_text("# Offline\n\nInline $\\boldsymbol r_i$ and display\n\n$$\\omega^\\top r$$\n")
    jb = Path(sys.executable).with_name("jupyter-book")
    subprocess.run([str(jb), "build", str(tmp_path), "-W", "-n", "--quiet"], check=True, capture_output=True)
    html = (tmp_path / "_build/html/index.html").read_text()
    scripts = re.findall(r'<script[^>]*\ssrc="([^"]+)"', html)
    assert scripts and not [s for s in scripts if s.startswith(("http:", "https:", "//"))], scripts
    mathjax = [s for s in scripts if "mathjax" in s.lower()]
    assert mathjax and all((tmp_path / "_build/html" / s).is_file() for s in mathjax), mathjax
    assert "\\boldsymbol r_i" in html  # the TeX is there for the local MathJax to typeset
