"""The certificate: the invariant set W of the sampled, delayed, noisy loop on the table's cells
(``core``), from the one-period flow bounds (``flow``), the fallback's closed-form bound F
(``fallback``), the safety game's greatest fixed point (``game``), the guard's decision rule
(``guard``); ``check``, ``sim`` and ``adversary`` test it in closed loop, ``report`` runs it all."""
