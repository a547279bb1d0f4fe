"""Secret redaction rules, and the progress display on a terminal and in logs."""

from __future__ import annotations

import io

from sgnav.progress import EpisodeProgress
from sgnav.secrets import is_secret_key, redact, scrub, secret_values


def test_secret_keys_are_words_not_substrings():
    assert is_secret_key("score.llm.api_key") and is_secret_key("x.access_token") and is_secret_key("db.password")
    assert not is_secret_key("score.llm.max_tokens") and not is_secret_key("score.llm.api_key_env")
    assert not is_secret_key("prompt_tokens")


def test_redaction_covers_nested_secret_mappings_and_free_text():
    config = {"a": {"credentials": {"user": "bob", "pw": "hunter22"}, "token": "abcd1234", "max_tokens": 5}}
    assert redact(config) == {"a": {"credentials": "***", "token": "***", "max_tokens": 5}}
    secrets = secret_values(config)
    assert secrets == {"hunter22", "abcd1234"}
    assert scrub("a.token=abcd1234 pw hunter22", secrets) == "a.token=*** pw ***"


class FakeTerminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_plain_lines_when_not_a_terminal():
    stream = io.StringIO()
    progress = EpisodeProgress(total=3, done=1, successes=1, label="job", stream=stream)
    progress.episode_done(False, "ep_2")
    progress.close()
    assert "[job] 2/3 episode=ep_2 success=0 SR=0.500 ETA=" in stream.getvalue()


def test_rich_bar_on_a_terminal_shows_done_sr_and_eta():
    stream = FakeTerminal()
    progress = EpisodeProgress(total=4, done=0, successes=0, label="job", stream=stream)
    progress.episode_done(True, "ep_0")
    progress.episode_done(False, "ep_1")
    progress.close()
    shown = stream.getvalue()
    assert "2/4" in shown and "SR 0.500" in shown and "episode=" not in shown
