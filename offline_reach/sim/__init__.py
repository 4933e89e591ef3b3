"""Closed-loop ground truth: the fs_ecu controller and vehicle model simulated against adversarial
leads (``simulate.ClosedLoop`` and its compiled batch kernel ``kernels``), shared by the table
pipeline (tightening, verification) and by the certificate's checks."""
