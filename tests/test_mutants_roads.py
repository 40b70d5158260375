"""Tests that kill mutants (notes/mutation-testing.md)."""
