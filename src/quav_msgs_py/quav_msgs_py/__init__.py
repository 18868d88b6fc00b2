"""The ROS 2 interface of quav-ftc: node and topic ``names``, ``qos`` profiles, the ``topics``
table, message ``converters`` and the serialized ``cdr_codec``. Only standard message types."""
