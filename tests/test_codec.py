"""swpd.codec: every codec speaks one dialect, ``receive_data(bytes) -> list[Event]``.

Each codec is fed a golden vector (protocols/vectors/) through ``receive_data`` and must
give the events its own tests expect, every one a :class:`swpd.codec.Event`; the older
entry points (``feed``, ``receive``, ``accept``) give the same.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from swpd.codec import Codec, Event
from swpd.plc import LineDecoder, LineReceived, LineTooLong
from swpd.robot import bsc
from swpd.robot import eserver as es
from swpd.robot import hses as h

VECTORS = Path(__file__).resolve().parents[1] / "protocols" / "vectors"
HSES = {v["name"]: v for v in yaml.safe_load((VECTORS / "hses.yaml").read_text())["vectors"]}
ESERVER = yaml.safe_load((VECTORS / "eserver.yaml").read_text())
BSC = {v["name"]: v for v in yaml.safe_load((VECTORS / "bsc.yaml").read_text())["blocks"]}


def unhex(s: str) -> bytes:
    return bytes.fromhex(s.replace(" ", ""))


def events_of(codec, data: bytes) -> list[Event]:
    assert isinstance(codec, Codec)
    events = codec.receive_data(data)
    assert isinstance(events, list) and all(isinstance(e, Event) for e in events), events
    return events


def test_every_codec_is_a_codec():
    for codec in (LineDecoder(64), es.ClientProtocol(), es.ServerProtocol(), bsc.Link(),
                  h.ClientExchange(), h.RequestDecoder()):
        assert isinstance(codec, Codec), type(codec).__name__


def test_plc_lines():
    assert events_of(LineDecoder(16), b"PING\r\nSTATUS\nGUIDE 3 and far too long\r\n") == [
        LineReceived("PING"), LineReceived("STATUS"), LineTooLong(26)]   # the line's 26 bytes, LF included
    assert LineDecoder.feed is LineDecoder.receive_data


def test_ethernet_server_both_ends_on_the_golden_connect_and_rstats():
    connect, rstats = ESERVER["connect"][0], ESERVER["commands"][0]
    server = es.ServerProtocol()
    assert events_of(server, connect["request"].encode()) == [es.ConnectRequest(-1)]
    assert events_of(server, rstats["request"].encode()) == [es.CommandRequest("RSTATS", 0)]
    client = es.ClientProtocol()
    client.connect(-1)
    assert events_of(client, connect["reply"].encode()) == [
        es.Connected("NX Information Server(Ver. swpd-sim) Keep-Alive:-1")]
    client.command("RSTATS")
    assert events_of(client, (rstats["reply"] + rstats["answer"]).encode()) == [
        es.CommandAccepted("RSTATS"), es.Answer("RSTATS", "196,64")]
    assert events_of(es.ServerProtocol(), b"HELLO\r\n")[0].__class__ is es.Malformed


def test_serial_link_receives_the_golden_block():
    vec = BSC["command_rstats"]
    link = bsc.Link(priority=False)
    opened = events_of(link, bytes([bsc.ENQ]))
    assert bsc.Send(bsc.ACK0) in opened
    got = events_of(link, unhex(vec["hex"]))
    assert bsc.Send(bsc.ACK1) in got
    assert bsc.MessageReceived(vec["header"], vec["text"]) in got + events_of(link, bytes([bsc.EOT]))
    assert bsc.Link.receive is bsc.Link.receive_data


def test_hses_client_reply_and_drops():
    vec = HSES["status_ready"]
    x = h.ClientExchange()
    frame = x.start(h.status_request())
    reply = bytearray(unhex(vec["reply"]))
    reply[11] = frame[11]                           # the id the exchange gave its request
    [got] = events_of(x, bytes(reply))
    assert isinstance(got, h.ReplyReceived) and got.reply == h.decode_reply(bytes(reply))
    [again] = events_of(x, bytes(reply))            # a second copy answers nothing in flight
    assert isinstance(again, h.DatagramDropped) and x.dropped == 1
    x.start(h.status_request())
    assert x.accept(b"garbage") is None and x.dropped == 2


def test_hses_server_request_bad_request_and_not_a_request():
    vec = HSES["status_ready"]
    request = unhex(vec["request"])
    [got] = events_of(h.RequestDecoder(), request)
    assert got == h.RequestReceived(h.decode_request(request))
    bad = bytearray(request)
    bad[12] = 1                                     # a block number in a request
    [refused] = events_of(h.RequestDecoder(), bytes(bad))
    with pytest.raises(h.HsesFormatError) as exc:
        h.decode_request(bytes(bad))
    assert refused == h.BadRequest(request[29], request[11], exc.value.added_status, str(exc.value))
    for junk in (b"", b"XERC" + bytes(40), unhex(vec["reply"])):   # too short, not 'YERC', a reply
        [ignored] = events_of(h.RequestDecoder(), junk)
        assert isinstance(ignored, h.NotARequest)
