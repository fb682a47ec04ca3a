"""One-sampler linear ZOH loops: the closed-form, tight and lifted methods, their exact periodic limits, the
linear certificate and its verifier.

The data flow: a :class:`~._loop.LinearLoop` (``x' = A x + B u``, ``u = K (C x + e)``) → the methods
(``_lmi``/``_tau``: closed form; ``_tight_claims``/``_tight_sdp``/``_tight``: a timer-dependent ``P(eta)``;
``_lifted_*``: a common Lyapunov function of the sampled state on a sound cover of the intervals) →
:func:`~._certify.certify_linear` → the :class:`~._certificate.Certificate` → :func:`~._verify.verify`.
Each method's inequalities are stated once (``*_claims``) and read by the search, the recheck and the exact
verifier through :mod:`hai_analysis.certify.core`.  The public names are exported by
:mod:`hai_analysis.certify`.
"""
