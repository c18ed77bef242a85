"""Run reports: the figures and numbers of an optimization or comparison directory
(``codesign report``).  This layer reads runs (``codesign.optimize``) and re-simulates designs
(``codesign.sim``) with the analysis of ``codesign.analysis``; nothing below it imports it."""
