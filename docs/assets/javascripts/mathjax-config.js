// MathJax settings of the site: typeset only what pymdownx.arithmatex marked
// (class "arithmatex"), with the \( \) and \[ \] delimiters it writes.  The
// renderer itself is assets/mathjax/tex-svg-full.js, shipped in the site.
window.MathJax = {
  tex: {
    inlineMath: [["\\(", "\\)"]],
    displayMath: [["\\[", "\\]"]],
    processEscapes: true,
    processEnvironments: true,
  },
  options: {
    ignoreHtmlClass: ".*|",
    processHtmlClass: "arithmatex",
  },
  svg: { fontCache: "global" },
};
