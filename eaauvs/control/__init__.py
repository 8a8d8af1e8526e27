"""Control building blocks for action agents."""

from .pid import PID, PIDGains, RateLimiter

__all__ = ["PID", "PIDGains", "RateLimiter"]
