"""The gain certificate: everything Lemma 1 and the switching law give for a design, as JSON.

``certify(design)`` and ``certify_many(designs)`` share one batched computation (the casadi
evaluations of every design run together), so a sweep is not a loop of single certificates.
``verify`` recomputes a certificate from the design it embeds and names every field that
differs.

What is computed (section 3.2, Lemma 1 and the switching law of section 3.3; n joints, the design's
``[arm]``, 5 by default):

1. gains k1, k2, l1, l2 (from poles with python-control, or given), A_K and A_L checked Hurwitz;
2. P_K, P_L from A^T P + P A = -I, the residual; ||P_K||, ||P_L||, ||K||, ||BK||; M and m;
   sigma = 2 sqrt(n) ||P_K|| + 4 sqrt(n) ||K|| ||P_K|| ||P_L||;
3. eps* = sup{e : T(eps) > 0 on (0, e)} by casadi, worst case over rho in [rho_min, rho_max] and
   every rate c' in [0, c]; the closed form at the same point beside it; d optimised when asked;
4. switching: theta0 = T0 = 1/(sigma eps0), eps_i = 1/(sigma a^i T0), the number of switches after
   which eps_i < eps*, and the dead-zone constant 2 M varsigma of theta-dot, varsigma =
   max(eps0 ||P_L||, ||P_K||);
5. the linear closed-loop check (:mod:`exo_design.design.linear`);
6. the LMI (:mod:`exo_design.design.lmi`, section ``lmi``): eps*_LMI by scan and bisection up to the
   linear limit, and float64-verified evidence (P, multipliers, margin, tracking bound) at eps*_LMI,
   at the operating eps and at every eps of the switching sequence below eps*_LMI down to Lemma 1's
   eps*; its own verdict and ``switches_to_certified``;
7. the sampled-data check (:mod:`exo_design.design.sampled`, section ``sampled``): eps_min at the
   design's ``[implementation]`` rate, delay and observer discretisation (1 kHz, one sample and
   "exact" when it declares none; the section says which), the certified eps window (eps_min,
   eps* of the deciding proof), and the spectral radius at the operating eps.

Two verdicts, ``verdicts = {"lemma1": ..., "lmi": ...}``; ``verdict`` is that of the proof the
design's ``[check] by`` names (default "lmi"), and decides the exit code, except that an operating
eps at which the sampled loop is unstable is never certified. The LMI certifies an operating eps
when it holds verified evidence there (without one: when eps*_LMI > 0).

Lemma 1's verdict: "certified" only when eps* is a finite positive number that a recomputation confirms
(the closed form agrees to :data:`CONFIRM_RTOL`, and T(eps) is positive definite by float64
eigenvalues at eps*/1000, eps*/2 and eps* (1 - 1e-6)), and, if an operating eps is given,
eps < eps* and the linear closed loop is stable there; "not certified" otherwise. The reasons
say which. A number that overflowed or a NaN anywhere in the chain never becomes a verdict: it
raises :class:`~exo_design.errors.ComputationError` (exit code 3), and the design's documented
ranges (:data:`~exo_design.design.sections.LIMITS`) keep the chain in float64's range.

Provenance: ``input_sha256`` is the SHA-256 of the design file as read (of the canonical design
when it was built in Python), ``design_sha256`` that of the canonical design content, and
``input`` the file's text with the ``--set`` overrides applied to it; :func:`verify` rebuilds the
design from that input and refuses a certificate whose hashes, design, verdict or numbers do not
follow from it. It does not solve the LMI again: it re-checks every evidence entry by float64
eigenvalues and rebuilds the LMI's section from the entries that verify.

The rooms: :mod:`.fields` (the fields' table and the read-only :class:`Certificate`), :mod:`.certify` (the
computation, batched, and its cache), :mod:`.verify` (provenance and recomputation) and :mod:`.words` (the
verdict in words).
"""

from .certify import certify, certify_cached, certify_many, trajectory_certificate
from .fields import CONFIRM_RTOL, FIELDS, SCHEMA, VERDICTS, VERIFY_RTOL, Certificate
from .verify import verify
from .words import verdict_text

__all__ = ["Certificate", "verdict_text", "certify", "certify_many", "certify_cached", "verify",
           "trajectory_certificate", "SCHEMA", "FIELDS", "VERDICTS",
           "VERIFY_RTOL", "CONFIRM_RTOL"]  # fmt: skip
