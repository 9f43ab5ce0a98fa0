"""The one exception the command line turns into a clean message and exit status 2."""


class InputError(Exception):
    """Bad input: the message names the file, the row or field, and what was expected."""

    def __init__(self, message: str, path=None, row: int | None = None, field: str | None = None):
        where = []
        if path is not None:
            where.append(str(path))
        if row is not None:
            where.append(f"row {row}")
        if field is not None:
            where.append(f"field '{field}'")
        self.path, self.row, self.field = path, row, field
        text = f"{': '.join(where)}: {message}" if where else message
        # One line, whatever a file or a library put into it (str.splitlines' line breaks).
        super().__init__(" ".join(text.splitlines()))
