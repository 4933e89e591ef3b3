"""Safety tables: a reach config (``config``) is solved (``solve``), tightened to a sound table
(``tighten``), checked at its far edges (``edges``), verified by simulation (``verify``), exported
(``export_c``); ``build`` runs the whole pipeline. The shipped reach configs live in ``configs/``."""
