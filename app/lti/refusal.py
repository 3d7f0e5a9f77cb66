"""A refused LTI login or launch: what an LMS administrator reads, and what the log keeps."""

from __future__ import annotations


class LaunchRefused(Exception):
    """A login or launch nxtlab will not accept.

    ``problem`` says what is wrong and ``advice`` what to change, in the words of the LMS's tool
    form; ``detail`` (the log's, never shown) names the values compared. ``retry_in_window``
    offers to restart the login in a new window (the browser blocked the cookie in the frame).
    """

    def __init__(
        self,
        problem: str,
        advice: str,
        *,
        detail: str = "",
        status: int = 400,
        retry_in_window: str | None = None,
    ) -> None:
        super().__init__(problem)
        self.problem = problem
        self.advice = advice
        self.detail = detail
        self.status = status
        self.retry_in_window = retry_in_window
