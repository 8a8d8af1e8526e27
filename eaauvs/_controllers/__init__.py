"""Control building blocks for action agents."""

from .pid import PID, PIDGains, RateLimiter, RateLoop

__all__ = ["PID", "PIDGains", "RateLimiter", "RateLoop"]
