"""The one error of bag reading."""


class BagError(ValueError):
    """A bag that cannot be read at all, or not past some damage; the message names it."""
