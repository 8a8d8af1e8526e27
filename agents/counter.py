"""An agent that publishes a counter and counts what it receives: for benchmarks and checks."""

from __future__ import annotations

from pydantic import Field

from eaauvs import Agent, Counter, Params


class CounterParams(Params):
    publish: str | None = Field(None, description="key suffix under bench/ to publish a Counter on each step")
    receive: str | None = Field(None, description="key suffix under bench/ to receive Counters from")


class CounterAgent(Agent[CounterParams]):
    """Publishes one Counter per step and drains what it subscribed to."""

    Params = CounterParams
    loop = "fast"

    async def setup(self) -> None:
        p = self.params
        self.key = f"bench/{p.publish}" if p.publish else None
        self.sub = self.ctx.subscribe(f"bench/{p.receive}", Counter, maxlen=1024) if p.receive else None
        self.n = 0
        self.received = 0

    def step(self) -> None:
        if self.key is not None:
            self.ctx.publish(self.key, Counter(t=self.ctx.now(), n=self.n))
            self.n += 1
        if self.sub is not None:
            self.received += len(self.sub.drain())
