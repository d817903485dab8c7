"""Sphinx configuration (MyST Markdown pages, numpydoc API reference, sphinx-gallery)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent / "_ext"))  # gallery_support

project = "toolbox"
author = "toolbox developers"
copyright = "2026, toolbox developers"

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "sphinx-mathjax-offline",  # MathJax from the build, not a CDN: the pages work offline
    "sphinx_gallery.gen_gallery",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence"]
myst_heading_anchors = 3
# sphinx-gallery's pages of execution times load jQuery and DataTables from a CDN: their
# .rst files are written (the times are in them) but not built into pages.
exclude_patterns = ["_build", "_ext", "_templates", "gallery/GALLERY_HEADER.rst",
                    "sg_execution_times.rst", "auto_*/sg_execution_times.rst"]

# The gallery, executed at build time: docs/gallery/ (the paper's figures, baselines, the
# robust variant, a study file) and the repository's examples/ (each script as it is;
# my_parts.py, the module the others import, is shown but not run on its own). The
# toolbox's own Figure objects and the PNG files a study writes are shown by
# gallery_support.scrape (pyplot figures by sphinx-gallery's matplotlib scraper).
sphinx_gallery_conf = {
    # examples/ first: its scripts import my_parts by name, and the gallery's study page
    # then finds that module (--import of the same file returns it, not a second copy).
    "examples_dirs": ["../examples", "gallery"],
    "gallery_dirs": ["auto_examples", "auto_gallery"],
    "filename_pattern": r"^(?!.*my_parts\.py$)",
    "within_subsection_order": "FileNameSortKey",
    "image_scrapers": ("matplotlib", "gallery_support.scrape"),
    "reset_modules": ("matplotlib", "gallery_support.reset"),
    "reset_argv": "gallery_support.argv",
    "min_reported_time": 0,
    "remove_config_comments": True,
    "show_memory": False,
}

# pydata-sphinx-theme, as numpy, scipy and pandas use. Its fonts and scripts are in the
# build (no web fonts, no CDN), and so is MathJax (sphinx-mathjax-offline). The header
# links to four sections (_templates/navbar-sections.html): the user guide (the
# narrative pages, each with the list of them on its left), the gallery, the examples,
# the API reference.
html_theme = "pydata_sphinx_theme"
html_title = "toolbox"
html_static_path = ["_static"]
html_favicon = "_static/favicon.svg"
templates_path = ["_templates"]
html_context = {"default_mode": "auto"}  # light or dark as the reader's system says
html_theme_options = {
    "navbar_align": "left",
    "navbar_center": ["navbar-sections"],
    "navbar_persistent": ["search-button-field"],
    "show_toc_level": 2,
    "navigation_depth": 3,
    "show_nav_level": 1,
    "secondary_sidebar_items": ["page-toc", "sourcelink"],
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version", "theme-version"],
}
_guide = sorted(p.stem for p in Path(__file__).parent.glob("*.md") if p.stem != "index")
html_sidebars = {"index": [], **{page: ["sidebar-guide"] for page in _guide}}

autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
numpydoc_show_class_members = False
numpydoc_validation_checks = set()
suppress_warnings = ["myst.header"]
