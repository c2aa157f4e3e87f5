"""The CAN bench: settings, protocol (DBC + alive counter + CRC), bus access, socketcand hub.

Modules (imported explicitly; this package imports none of them, so that the standalone hub
``python -m hils.bench.socketcand_server`` starts without loading python-can or cantools):

* ``settings``: ``load_bench(name_or_path)`` -> ``BenchSettings`` (``models/benches/*.toml``);
* ``protocol``: ``load_database``, ``Transmitter``, ``Receiver`` built from the bench DBC;
* ``crc``: ``crc8_sae_j1850``;
* ``bus``: ``open_bus(bus_settings, **overrides)``, ``drain(bus, max_frames)``;
* ``socketcand_server``: ``SocketcandHub``, the loopback CAN hub python-can's ``socketcand``
  interface connects to.

Layering: may import ``hils.physics``; never ``hils.realtime``.
"""
