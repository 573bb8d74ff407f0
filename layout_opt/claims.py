"""Claims on the shared work of one study, so that several drivers can share one journal.

A driver claims an item (`generation:<g>` before it journals a generation's proposals,
`candidate:<id>` before it evaluates a candidate) by inserting a row in the table
`mss_layout_claims` of the journal's database: the primary key makes the claim atomic on any
SQL database (SQLite, PostgreSQL, ...). A claim whose owner is gone is stale and may be taken
over: on this host when the owner's process no longer exists (so a resumed run takes over at
once), elsewhere when its heartbeat is older than `STALE_AFTER_S`.
"""

import os
import socket
import threading
import time
import uuid

import sqlalchemy

from mss import process_alive

STALE_AFTER_S = 120.0
HEARTBEAT_S = 15.0
TABLE = "mss_layout_claims"


class Claims:
    """The claims of one driver in one study; a daemon thread keeps its heartbeat."""

    def __init__(self, storage_url: str, study: str):
        self.study = study
        self.host = socket.gethostname()
        self.owner = f"{self.host}:{os.getpid()}:{uuid.uuid4().hex[:8]}"
        self.engine = sqlalchemy.create_engine(storage_url)
        metadata = sqlalchemy.MetaData()
        self.table = sqlalchemy.Table(
            TABLE, metadata,
            sqlalchemy.Column("study", sqlalchemy.String(256), primary_key=True),
            sqlalchemy.Column("item", sqlalchemy.String(64), primary_key=True),
            sqlalchemy.Column("owner", sqlalchemy.String(256), nullable=False),
            sqlalchemy.Column("beat", sqlalchemy.Float, nullable=False),
        )
        metadata.create_all(self.engine)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._keep_beating, daemon=True)
        self._thread.start()

    def claim(self, item: str) -> bool:
        """True if this driver now holds `item` (it may already have held it)."""
        t = self.table
        try:
            with self.engine.begin() as db:
                db.execute(t.insert().values(study=self.study, item=item, owner=self.owner, beat=time.time()))
            return True
        except sqlalchemy.exc.IntegrityError:
            pass
        with self.engine.begin() as db:
            row = db.execute(sqlalchemy.select(t.c.owner, t.c.beat).where(t.c.study == self.study, t.c.item == item)).first()
            if row is None:
                return self.claim(item)
            if row.owner == self.owner:
                return True
            if not self._stale(row.owner, row.beat):
                return False
            taken = db.execute(
                t.update().where(t.c.study == self.study, t.c.item == item, t.c.owner == row.owner, t.c.beat == row.beat)
                .values(owner=self.owner, beat=time.time())
            )
            return taken.rowcount == 1

    def release(self, item: str) -> None:
        t = self.table
        with self.engine.begin() as db:
            db.execute(t.delete().where(t.c.study == self.study, t.c.item == item, t.c.owner == self.owner))

    def _stale(self, owner: str, beat: float) -> bool:
        host, pid, _ = owner.rsplit(":", 2)
        if host == self.host and not process_alive(int(pid)):
            return True
        return time.time() - beat > STALE_AFTER_S

    def _keep_beating(self) -> None:
        t = self.table
        while not self._stop.wait(HEARTBEAT_S):
            try:
                with self.engine.begin() as db:
                    db.execute(t.update().where(t.c.owner == self.owner).values(beat=time.time()))
            except sqlalchemy.exc.SQLAlchemyError:
                pass  # a missed beat only risks a takeover after STALE_AFTER_S, never a lost result

    def close(self) -> None:
        self._stop.set()
        t = self.table
        with self.engine.begin() as db:
            db.execute(t.delete().where(t.c.owner == self.owner))
        self.engine.dispose()


class SoleDriver:
    """The claims of a driver that shares its journal with no other: it holds every item."""

    def claim(self, item: str) -> bool:
        return True

    def release(self, item: str) -> None:
        pass

    def close(self) -> None:
        pass
