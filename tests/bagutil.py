"""Reading a bag with stock rosbags only — no rcdpr code on the read path (tests of rcdpr.bag).

Used by tests/test_bag.py and tests/ros/test_bag_stock.py.
"""

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
INSTALLED = ROOT / "install" / "rcdpr_msgs" / "share" / "rcdpr_msgs" / "msg"


def stock_read(path):
    """Every message of a bag decoded by stock rosbags: ``[(topic, type, t, message, raw)]``.

    ``AnyReader`` builds its type store from the definitions embedded in the bag (and checks
    their RIHS01 hashes) and decodes with ``Typestore.deserialize_cdr`` (which rejects more than
    3 trailing bytes); each message is also decoded by a stock Jazzy type store with the
    ``rcdpr_msgs`` ``.msg`` files registered the stock way (``get_types_from_msg``) and must
    give the same message.
    """
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    jazzy = get_typestore(Stores.ROS2_JAZZY)
    msg_dir = INSTALLED if INSTALLED.is_dir() else ROOT / "rcdpr_msgs" / "msg"
    types = {}
    for f in sorted(msg_dir.glob("*.msg")):
        types.update(get_types_from_msg(f.read_text(), f"rcdpr_msgs/msg/{f.stem}"))
    jazzy.register(types)
    out = []
    with AnyReader([Path(path)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            again = jazzy.deserialize_cdr(raw, conn.msgtype)
            assert repr(again) == repr(msg), conn.topic
            out.append((conn.topic, conn.msgtype, t, msg, bytes(raw)))
    return out
