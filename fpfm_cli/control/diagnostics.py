"""The potential-field controller's diagnostics: the trace columns it declares (the FIS's four
inputs and three gains, Section 3.2), also those of a scored recording's PFM. Kept apart from
the controller so that readers of traces need no kernel."""

POTENTIAL_FIELD = ("d_tar", "d_obs", "d_neb1", "d_neb2", "k_tar", "k_obs", "k_form")
