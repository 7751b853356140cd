"""Zenoh and its security: ``pki`` (certificates) < ``zsecurity`` (TLS and the access rules
of docs/security.md) < ``zsession`` (sessions, from command-line options, and the callback
to event-loop hand-off) < ``watch`` (liveliness for scripts); ``certs_cli`` is
``dias-certs``."""
