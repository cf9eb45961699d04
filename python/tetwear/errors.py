"""Errors meant for users. Each renders as one line that names the file, the field or key, and what
was expected, so the fix is obvious; the CLI prints it and exits with status 2."""


class TetwearError(Exception):
    """Base of every error a user can fix (bad input, missing file, unusable checkpoint)."""


def _describe_got(got):
    if isinstance(got, str):
        return repr(got) if len(got) <= 60 else repr(got[:57] + "...")
    text = repr(got)
    return text if len(text) <= 60 else text[:57] + "..."


class InputError(TetwearError):
    """Bad input file content: ``FILE: FIELD: expected ... (got ...)``."""

    def __init__(self, file, field, expected, got=None, hint=None):
        self.file = str(file)
        self.field = str(field)
        self.expected = str(expected)
        self.got = got
        self.hint = hint
        super().__init__(self._message())

    def _message(self):
        msg = f"{self.file}: {self.field}: expected {self.expected}"
        if self.got is not None:
            got = self.got if isinstance(self.got, Raw) else _describe_got(self.got)
            msg += f" (got {got})"
        if self.hint:
            msg += f"; {self.hint}"
        return msg


class SceneError(InputError):
    """Invalid scene: ``FILE: KEY: expected ... (got ...)`` with KEY dotted (``walls[2].normal``)."""

    def __init__(self, file, key, expected, got=None, hint=None):
        super().__init__(file, key, expected, got, hint)

    @property
    def key(self):
        return self.field


class Raw(str):
    """A ``got`` text shown as is (a description such as 'nothing'), not quoted as a value."""


class StabilityError(TetwearError):
    """A knob outside the range where a run stays finite, conservative and meaningful, found when
    the scene is built or while it runs (tetwear.model.stability): ``SOURCE: KNOB = VALUE: WHY; safe
    range: RANGE``. The run stops there instead of producing NaN, losing debris or giving a
    silently wrong answer; the CLI prints the line and exits with status 2."""

    def __init__(self, knob, value, safe_range, why, source="scene", hint=None):
        self.knob = str(knob)
        self.value = value
        self.safe_range = str(safe_range)
        self.why = str(why)
        self.source = str(source)
        self.hint = hint
        shown = f"{value:.4g}" if isinstance(value, float) else str(value)
        msg = f"{self.source}: {self.knob} = {shown}: {self.why}; safe range: {self.safe_range}"
        if hint:
            msg += f"; {hint}"
        super().__init__(msg)
