"""Sphinx configuration (MyST Markdown pages, numpydoc API reference)."""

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
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence"]
myst_heading_anchors = 3
exclude_patterns = ["_build"]

# pydata-sphinx-theme, as numpy, scipy and pandas use. Its fonts and scripts are in the
# build (no web fonts, no CDN), and so is MathJax (sphinx-mathjax-offline).
html_theme = "pydata_sphinx_theme"
html_title = "toolbox"
html_theme_options = {
    "navbar_align": "left",
    "show_toc_level": 2,
    "navigation_depth": 3,
    "show_nav_level": 1,
    "secondary_sidebar_items": ["page-toc", "sourcelink"],
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version", "theme-version"],
}
html_sidebars = {"index": []}

autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
numpydoc_show_class_members = False
numpydoc_validation_checks = set()
suppress_warnings = ["myst.header"]
