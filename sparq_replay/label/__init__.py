"""The label wing: a person as the teacher. ``picture`` PyBullet's top-down picture of a logged state,
``session`` the steps asked, ``answers`` the checksummed answer table, ``server`` the browser page
(``sparq-replay label``), ``relabel`` answers into a dense log, ``teacher`` the person measured as an oracle
config.
"""
