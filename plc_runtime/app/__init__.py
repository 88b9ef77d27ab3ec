"""The composition root: the command line, the daemon, and what shows them to a person.

Nothing outside ``app/`` imports it.
"""
