"""Motion control laws: the paper's sliding-mode controller (Section III-B), the Dall'Osto
drive-to-pose baseline, command limits, and the common ``ControlLaw`` interface."""
