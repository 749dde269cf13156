"""modalsuper: closed-form modal-superposition elastodynamics of free elastic bodies."""

__version__ = "0.1.0"
