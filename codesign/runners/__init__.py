"""Runners that simulate: the validations (``codesign validate``: tracking over trials, push
recovery) and the held-out trials of designs.  They run episodes (``codesign.sim``) and measure them
with the pure analysis of ``codesign.analysis``, which simulates nothing."""
