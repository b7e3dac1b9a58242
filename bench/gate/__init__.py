"""The regression gate: two runs compared (``compare``), the noise of a timing
(``noise``), effects of whole groups of cases (``groups``), earlier nightlies and trends
(``history``), change points (``changepoints``), the nightly's confirmation pass
(``confirm``) and the nightly itself (``nightly``). docs/gate.md says each statistical
choice and why; docs/architecture.md, "The regression gate", where each piece lives."""
