"""Tokens: what a valid one looks like, and vectorised joins (token -> row for hundreds of thousands of
tokens without a Python loop).

nuScenes tokens are 32 lowercase hexadecimal digits. einet accepts any 1 to 64 letters, digits, '_' or '-',
so that datasets in the nuScenes layout with other identifiers load too: such a token can never be '..',
hold a path separator or start with a dot, so a file named after it stays in its folder (the cache names
each frame's file after its sample token). As 128-bit numbers, 32-hex-digit tokens are sorted and searched
as two uint64 words with NumPy; any table whose tokens are not all of that form falls back to a dict.
"""

from __future__ import annotations

import re

import numpy as np

from ..errors import DatasetError

TOKEN_PATTERN = "^[0-9A-Za-z_-]{1,64}$"
TOKEN_RULE = "1-64 letters, digits, '_' or '-' (nuScenes tokens are 32 hex digits)"
_TOKEN = re.compile(TOKEN_PATTERN)


def check_token(token, where: str) -> str:
    """`token` itself if it is a valid token, else DatasetError naming `where` it came from."""
    if not isinstance(token, str) or not _TOKEN.match(token):
        raise DatasetError(f"{where}: {token!r} is not a token ({TOKEN_RULE})")
    return token


def hex_words(tokens: list[str]) -> np.ndarray | None:
    """(N, 2) big-endian uint64 words of 32-hex-digit tokens, or None if any token is not of that form."""
    if not tokens or set(map(len, tokens)) != {32}:
        return None
    try:
        raw = bytes.fromhex("".join(tokens))
    except ValueError:
        return None
    return np.frombuffer(raw, dtype=">u8").reshape(-1, 2).astype(np.uint64)


class TokenIndex:
    """Row of each token of a fixed list; `lookup` answers many tokens at once (−1 where absent)."""

    def __init__(self, tokens: list[str]):
        words = hex_words(tokens)
        self._dict = None
        if words is not None:
            order = np.argsort(words[:, 0], kind="stable")
            high = words[order, 0]
            if len(high) < 2 or (high[1:] != high[:-1]).all():  # the high word alone identifies a row
                self._order, self._high, self._low = order, high, words[order, 1]
                self.unique = True
                return
        self._dict = {t: i for i, t in enumerate(tokens)}
        self.unique = len(self._dict) == len(tokens)  # False: a repeated token maps to its last row

    def lookup(self, tokens: list[str]) -> np.ndarray:
        if self._dict is None:
            words = hex_words(tokens)
            if words is not None and len(self._high):
                pos = np.minimum(np.searchsorted(self._high, words[:, 0]), len(self._high) - 1)
                found = (self._high[pos] == words[:, 0]) & (self._low[pos] == words[:, 1])
                return np.where(found, self._order[pos], -1).astype(np.int64)
            if not tokens:
                return np.zeros(0, np.int64)
            self._dict = {}  # unusual query tokens: answer through a dict built from the sorted words
            for i, (hi, lo) in zip(self._order, zip(self._high, self._low)):
                self._dict[f"{int(hi):016x}{int(lo):016x}"] = int(i)
        get = self._dict.get
        return np.fromiter((get(t, -1) for t in tokens), np.int64, len(tokens))
