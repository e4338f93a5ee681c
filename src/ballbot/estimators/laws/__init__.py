"""The estimators' laws, written once in the law subset (:mod:`ballbot.law.subset`).

``complementary`` and ``ekf`` are the entry modules (``reset`` and ``step``); ``attitude``,
``odometry`` and ``kinematics`` hold the law functions they share.
"""
