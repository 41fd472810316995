"""The files between stages, one module a file: its path relative to the results folder, its one writer and its
one reader, which validates what it reads and names the file in a one-line error. No other module parses these
files (tests/test_contracts.py greps for their names outside this package and common.smk)."""
