"""Research code kept apart from the product: provers and one-off studies, tested but not installed.

* :mod:`research.wedge`: a sound sufficient condition for wedge-freedom of a plan (docs/wedge_proof.md);
  not used by the verifier.
* :mod:`research.goal_grasp_slack`: gaps and probe margins of a certificate's goal grasp
  (``python -m research.goal_grasp_slack FILE``).
"""
