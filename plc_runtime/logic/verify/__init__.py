"""The verifier of the cell program: every input sequence of an abstraction up to a depth, six
invariants checked on every transition, a shortest counterexample when one breaks (docs/verify.md)."""
