# Copyright 2026 rcdpr developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""Exceptions as error codes and one-line messages, for every service and action of rcdpr.

Each interface has its table ``((exception class, code), ...)`` (first match wins) next to its
node; :func:`error_code_of` looks it up and :func:`error_message_of` gives the ``error_msg``:
the text of a core error (:class:`rcdpr.errors.RcdprError`: it names the field and what to
change), and for anything else one line naming an internal error by its type only -- never
the text of a Python exception, which may quote a whole request or a file system path. The
node logs such an exception in full (:func:`is_internal`).
"""

from rcdpr.errors import RcdprError

#: ``error_msg`` at most this long [characters]; a longer core message is cut.
MAX_MESSAGE = 500


def error_code_of(exc, table, default):
    """The code of the first ``(class, code)`` of ``table`` that ``exc`` is an instance of."""
    return next((code for cls, code in table if isinstance(exc, cls)), default)


def is_internal(exc) -> bool:
    """``exc`` is not a core error: a defect, to be logged with its traceback."""
    return not isinstance(exc, RcdprError)


def error_message_of(exc):
    """``error_msg`` of ``exc``: one line of at most :data:`MAX_MESSAGE` characters.

    Settings in a core message are named as request fields (``h1 = 10``, not the CLI's
    ``--h1 10``; :meth:`rcdpr.errors.RcdprError.render`), and numpy scalar reprs
    (``np.float64(-3.5)``) are plain numbers (:func:`rcdpr.errors.plain`). Anything else is
    ``internal error (TypeName); details in the node's log``.
    """
    if is_internal(exc):
        return f"internal error ({type(exc).__name__}); details in the node's log"
    line = ' '.join(exc.render('field').split())
    return line if len(line) <= MAX_MESSAGE else line[:MAX_MESSAGE - 3] + '...'
