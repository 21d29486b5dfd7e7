"""Chapters 2 and 3: parametric strict-feedback systems, their benchmark plants and schemes.

``plants`` holds the single-link manipulator (2.61-2.62) and the three-link cylindrical arm (3.64),
``loop`` the sampled, event-triggered loop with delays that runs a scheme against a plant
in-process. Chapter 2's schemes: ``etac`` (the proposed ETAC, n = 2, with the delay
compensation), ``etsmc`` (Appendix A.1's sliding-mode baseline) and ``xing`` (Xing et al.'s
fixed, relative and switching thresholds). Chapter 3's: ``sensor_etac`` (section 3.2's adaptive
sensor-side ETAC and the chapter's trigger) and ``state_predictor`` (section 3.3's predictor-based
scheme with state and input delays). ``benchmark`` makes scenarios of them (``ch2-manipulator``,
``ch3-cylindrical``), ``report`` and ``plots`` their tables and figures.
"""
