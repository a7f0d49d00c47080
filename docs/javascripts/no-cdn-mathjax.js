// mkdocs-jupyter would load MathJax from a CDN; the site typesets with its bundled KaTeX instead.
