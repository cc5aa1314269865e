"""Studies of the reference and of the judge: the planted-fault self-test (:mod:`.selftest`),
metamorphic checks of the reference (:mod:`.metamorphic`), numerical stability at extreme
scales and offsets (:mod:`.stress`), speed against accuracy (:mod:`.tradeoff`), and the
declared model a user's renderer matches best (:mod:`.suggest`)."""
