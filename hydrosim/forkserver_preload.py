"""Imported first by the sweep's forkserver (:func:`hydrosim.studies.sweep.executors.process_pool`): the
stop signals unblocked and the forkserver ended (SIGKILL) when the process that started it dies
(:func:`hydrosim.children.forkserver_started`); its workers, forked from it, end when it does. Not for
other processes: importing it ties the importing process to its parent."""

from hydrosim.children import forkserver_started

forkserver_started()
