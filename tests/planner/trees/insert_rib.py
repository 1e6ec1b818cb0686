"""A user's tree at two levels of detail: "insert rib-3 at Station1" with nothing else
named, then "insert rib-4 at Station1 with rib-carrier-1"."""

from syndicate.steps import deliver_spars_at, insert_rib_at
from tdl import goal


@goal
def main(ctx):
    yield deliver_spars_at("Station1")
    yield insert_rib_at("Station1", "rib-3")
    yield insert_rib_at("Station1", "rib-4", carrier="rib-carrier-1")
